"""The ``truckroad`` command line (argparse; each stage adds its subcommands)."""
