"""The one error of bag I/O."""


class BagError(Exception):
    """A bag cannot be written or read; the message names the file and the problem."""


def repair_hint(bag_dir) -> str:
    return f"run `comfort_eval repair {bag_dir}`"
