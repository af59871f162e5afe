"""Sub-commands beyond run/export-xml/config, registered into ``proleg.shell.cli``."""
