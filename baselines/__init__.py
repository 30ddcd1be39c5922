"""Reference population policies for the Min-LQG game, all with SB3's ``predict`` protocol."""

__all__: list[str] = []
