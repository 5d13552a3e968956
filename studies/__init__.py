"""Research studies and tuning reproductions: scripts that measure an idea with the library.

Run one from the repository root as ``python -m studies.<name>`` (each has ``--help``); they are
not installed and are not the user commands (those are ``jaxuwb <command>``, see
:mod:`jaxuwb.commands`). Their outputs go under ``results/<study>/``.
"""
