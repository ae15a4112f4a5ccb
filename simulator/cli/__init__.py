"""Command-line layer: parse arguments, call the library, turn known errors into one-line exits."""
