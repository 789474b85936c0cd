"""`python -m inon`: the same as the `inon` command."""

from inon._entry import main

main()
