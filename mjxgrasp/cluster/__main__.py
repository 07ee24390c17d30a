"""python -m mjxgrasp.cluster: see mjxgrasp.cluster.cli."""

from mjxgrasp.cluster.cli import main

raise SystemExit(main())
