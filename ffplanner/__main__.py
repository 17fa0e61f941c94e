import sys

from ffplanner.cli import main

sys.exit(main())
