"""One module per `mocap` subcommand (see processing/cli.py)."""
