import sys

from carma.cli import main

sys.exit(main())
