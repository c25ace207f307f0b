"""The faces: the command line (:mod:`lookaround.app.cli`) and the demo
(:mod:`lookaround.app.demo`). They compose the library's stages and hold no logic of their
own."""
