"""Command line: one module per subcommand, registered by ``twin.cli.main``."""
