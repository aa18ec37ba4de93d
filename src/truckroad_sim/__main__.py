"""``python -m truckroad_sim`` is the ``truckroad`` command."""

from truckroad_sim.cli.main import main

raise SystemExit(main())
