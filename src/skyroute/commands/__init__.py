"""The commands of the ``skyroute`` command line, one module per group; ``skyroute.cli`` assembles them."""
