"""The command-line tools. Each module has ``main(argv=None) -> int``; ``warp-humanoid <tool>``
(``warp_humanoid.cli.main``) and ``python scripts/<tool>.py`` call it."""
