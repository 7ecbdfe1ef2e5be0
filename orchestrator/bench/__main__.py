import sys

from orchestrator.bench.round_trips import main

sys.exit(main(sys.argv[1:]))
