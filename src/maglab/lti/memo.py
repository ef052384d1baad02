"""A bounded memo of pure results keyed by their inputs (interactive callers ask for the same ones again and again)."""


class BoundedMemo:
    """``key -> value`` for a pure computation; emptied when it holds ``size`` entries (no eviction order needed:
    the keys in use come back at once). Values are shared: store immutable ones (or read-only arrays)."""

    def __init__(self, size):
        self.size = size
        self._values = {}

    def get(self, key, compute):
        """The value remembered for ``key``, else ``compute()`` remembered."""
        value = self._values.get(key)
        if value is None:
            value = compute()
            if len(self._values) >= self.size:
                self._values.clear()
            self._values[key] = value
        return value


def zpk_key(zpk_):
    """A hashable key of a Zpk's content: its zeros' and poles' bytes and its gain."""
    return zpk_.zeros.tobytes(), zpk_.poles.tobytes(), float(zpk_.gain)
