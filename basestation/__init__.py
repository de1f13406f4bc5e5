"""The wireless board and its PC side: schedulers (broadcast, one-by-one, fast, slotted), loss statistics,
the serial link to the PC, and the `basestation` CLI a team watches at a competition.
"""
