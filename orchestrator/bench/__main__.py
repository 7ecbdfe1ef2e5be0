import sys

from orchestrator.bench.inproc import main

sys.exit(main(sys.argv[1:]))
