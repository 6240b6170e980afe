"""Subcommands of `tentacle-sim`; each module has `register(subparsers)`."""
