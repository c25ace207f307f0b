"""The ground floor: exception types, input checks, atomic file I/O and fingerprints, SE(2)
geometry. Imports nothing else of lookaround."""
