"""The foundations every other layer uses: units, the Earth, attitude conventions, sensor
layouts, the paper's tables, the exception classes and result formatting. Imports nothing
else of the package.
"""

__all__: list[str] = []
