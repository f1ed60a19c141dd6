"""The thesis's 33 verification tasks as data + code (see :mod:`verification_tasks.registry`)."""
