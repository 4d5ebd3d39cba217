"""One module per `omnitrack` subcommand group; each exposes add_parser(subparsers)."""
