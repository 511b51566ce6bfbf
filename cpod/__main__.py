from cpod.cli import main

main()
