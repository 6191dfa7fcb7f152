"""brushgraph: the command-line composition of engine/, events/, devices/ and simulators/."""

__version__ = "0.1.0"
