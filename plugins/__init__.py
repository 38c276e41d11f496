"""mcdf's built-in stages, one stage kind per module, registered through entry points."""
