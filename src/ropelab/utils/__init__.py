"""Small shared helpers: atomic I/O, seeding, device choice, logging and user errors."""
