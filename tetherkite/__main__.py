import sys

from tetherkite.app.cli import main

sys.exit(main())
