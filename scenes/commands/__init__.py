"""One module per `nomo` sub-command; each has register(subparsers) and run(args)."""
