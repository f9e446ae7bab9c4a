-- 003: the operator's care of the high-score boards: nicknames hidden from them, boards reset,
-- and who did what when. Games and their statistics are never touched: a hidden or reset entry
-- is off the boards only, and showing a nickname again brings its entries back.

-- A hidden nickname: every entry under it, now and later, compared without case ("BOB" is "bob").
CREATE TABLE hidden_nicknames (
    nickname_key text        PRIMARY KEY,  -- lower(nickname)
    nickname     text        NOT NULL CHECK (char_length(nickname) BETWEEN 1 AND 24),
    hidden_at    timestamptz NOT NULL DEFAULT now(),
    hidden_by    text        NOT NULL CHECK (char_length(hidden_by) <= 200)
);

-- A board reset: entries of games that ended before it are off that player count's board
-- (players NULL: every board).
CREATE TABLE board_resets (
    id       bigserial   PRIMARY KEY,
    players  smallint    CHECK (players BETWEEN 1 AND 10),
    reset_at timestamptz NOT NULL DEFAULT now(),
    reset_by text        NOT NULL CHECK (char_length(reset_by) <= 200)
);

CREATE INDEX board_resets_players_idx ON board_resets (players, reset_at DESC);

-- Every change to the boards, oldest first.
CREATE TABLE board_log (
    id       bigserial   PRIMARY KEY,
    at       timestamptz NOT NULL DEFAULT now(),
    action   text        NOT NULL CHECK (action IN ('hide', 'show', 'reset')),
    nickname text,
    players  smallint    CHECK (players BETWEEN 1 AND 10),
    by_whom  text        NOT NULL CHECK (char_length(by_whom) <= 200)
);
