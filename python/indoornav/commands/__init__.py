"""Subcommands of the ``indoornav`` command line (one module each; see ``indoornav.cli``)."""
