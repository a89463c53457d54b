"""Command-line parsing for this package's CLIs and train.py, evaluate.py: errors in one line."""
import argparse


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but a bad argument prints "PROG: error: MESSAGE (see --help)"
    alone, not the usage block above it (status 2, as argparse)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")
