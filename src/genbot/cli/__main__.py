"""`python -m genbot.cli ...` and `torchrun -m genbot.cli distill ...`: the `genbot` command."""

import sys

from genbot.cli import main

sys.exit(main())
