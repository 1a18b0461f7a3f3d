"""The demos behind `hairbot sim` and the scripts in `scenes/`: each builds a small scene from the library, runs
it and writes pictures and a summary. Not library code: nothing below the command line imports them."""
