"""One module per ``trajsig`` sub-command; each exposes ``register(subparsers)``."""
