"""The experiment presets, shipped with the package as ``lookaround.presets``: ``demo.toml``
(``lookaround demo``), ``demo-quick.toml`` (``--quick``), ``oxford-routes.toml`` (the 27 real
routes), ``pretrain.toml`` (the shipped networks) and ``pretrain-full.toml`` (the paper's
size, for a GPU machine)."""
