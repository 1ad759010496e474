from gaitwalk.cli.app import main

main()
