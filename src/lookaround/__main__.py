from lookaround.app.cli import main

main()
