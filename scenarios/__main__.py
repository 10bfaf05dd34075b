"""`python -m scenarios`: the same as the `v2v-sim` command."""

from scenarios.cli import main

raise SystemExit(main())
