"""Sub-commands of the ``fracctl`` command line, one module each (see :mod:`fracctl.cli`)."""
