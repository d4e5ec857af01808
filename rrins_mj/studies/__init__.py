"""Studies built on the library: Monte Carlo campaigns, regression runs against golden
results, the reproduction of the paper, and the schedule optimiser.

They take scenarios and return results (dictionaries, dataclasses, files); the command line
(``rrins_mj.cli``) is a thin layer over them, and they never parse arguments themselves.
"""

__all__: list[str] = []
