"""`python -m scenarios.cli`: the same as `v2v-sim`."""

from scenarios.cli import main

raise SystemExit(main())
