import sys

from controller.node import main

sys.exit(main())
