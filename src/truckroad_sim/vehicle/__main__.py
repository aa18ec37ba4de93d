"""``python -m truckroad_sim.vehicle [--check]``: regenerate ``models/truck_4x2.xml``."""

from truckroad_sim.vehicle.mjcf import main

raise SystemExit(main())
