from rocketid_cli.cli import main

main()
