"""One module per ``fieldtrack`` subcommand: ``add_parser(subparsers)`` and ``run(args)``."""
