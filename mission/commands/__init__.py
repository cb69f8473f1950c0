"""CLI subcommands: every module here has ``register(subparsers)`` that adds one subcommand.

Each subcommand's handler takes the parsed arguments and returns the process exit code
(0 done, 2 bad input, 1 failure).
"""
