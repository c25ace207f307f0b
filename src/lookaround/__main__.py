from lookaround.cli import main

main()
