"""cabrig comfort_eval: ISO 2631-1 evaluation, bag recording and reading."""
