"""The keys a recording player holds and the action they give, without pygame or a window.

:class:`KeyState` is the recorder's key state (:mod:`irlkit.data.recording`): the mapped keys
held, in the order they were pressed, and the action of that set. It takes key codes (any
integers), so the rules are testable without a display.
"""

from __future__ import annotations

__all__ = ["KeyState"]


class KeyState:
    """The mapped keys held and their action.

    Args:
        keymap: ``{keys: action}``; a set of keys held at once maps to its action (the keys in
            any order).
        noop: the action when no mapped key (or set) is held.
    """

    def __init__(self, keymap: dict[tuple[int, ...], int], noop: int) -> None:
        self.keymap = {tuple(sorted(k)): a for k, a in keymap.items()}
        self.relevant = frozenset(k for keys in keymap for k in keys)
        self.noop = noop
        self.pressed: set[int] = set()
        self.order: list[int] = []  # the held mapped keys, the last pressed last

    def press(self, key: int) -> bool:
        """``key`` went down; whether it is a mapped key (an unmapped one is not held)."""
        if key not in self.relevant:
            return False
        self.pressed.add(key)
        if key in self.order:
            self.order.remove(key)
        self.order.append(key)
        return True

    def release(self, key: int) -> None:
        """``key`` went up."""
        self.pressed.discard(key)
        if key in self.order:
            self.order.remove(key)

    def forget(self) -> None:
        """Keys held now count for nothing until they are released and pressed again."""
        self.pressed.clear()
        self.order.clear()

    def action(self) -> int:
        """The action of the keys held: the key map's for the set, else (a set it does not
        name, such as both arrows) the one of the mapped key pressed last, else the no-op."""
        held = tuple(sorted(self.pressed))
        if held in self.keymap:
            return self.keymap[held]
        for key in reversed(self.order):
            if key in self.pressed and (key,) in self.keymap:
                return self.keymap[(key,)]
        return self.noop
