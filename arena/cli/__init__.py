"""Subcommands of the `arena` CLI; each module offers `register(subparsers)`."""
