"""The experiment presets, shipped with the package as ``lookaround.presets``: ``demo.toml``
(``lookaround demo``), ``demo-quick.toml`` (``--quick``) and ``oxford-routes.toml``."""
