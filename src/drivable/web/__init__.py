"""The browser view's static files (``index.html`` and the three.js bundle built from ``web/``),
shipped in the package so that ``drivable view`` needs no network."""
