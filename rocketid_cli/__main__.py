from rocketid_cli.entry import main

main()
