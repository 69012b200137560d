"""The simulator harness: the world, both vehicles' firmware and a clock in one process."""
