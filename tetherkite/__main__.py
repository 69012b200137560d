import sys

from tetherkite.cli import main

sys.exit(main())
