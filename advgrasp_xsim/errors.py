"""The one exception type for mistakes a user can fix (bad mesh, bad JSON, a finger that misses).

The CLI turns a UserError into a one-line message and a non-zero exit; anything else is a bug.
"""


class UserError(Exception):
    """An input problem with a message meant for the user, one line, no traceback."""


class HandUnreachable(UserError):
    """The real (articulated) hand cannot execute this grasp: outside its stroke, its fingers cannot take the
    closing directions, or a link would start inside the object. A verdict about the hand, not a failure: the
    benchmark records it as `unreachable`."""
