import sys

from avc.cli import main

sys.exit(main())
