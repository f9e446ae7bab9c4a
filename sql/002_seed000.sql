-- 002: the path mission's state for microcontroller agents (the earlier system kept it in its
-- db.json): who said ready, whether the mission went, each agent's own pose estimate. One row per
-- agent and one for the mission; `paths_digest` says which goal paths the flags were for.

CREATE TABLE mission_state (
    id           smallint    PRIMARY KEY CHECK (id = 1),
    paths_digest text        NOT NULL CHECK (char_length(paths_digest) <= 64),
    go           boolean     NOT NULL,
    updated_at   timestamptz NOT NULL DEFAULT now()
);

CREATE TABLE agent_state (
    agent_id    integer          PRIMARY KEY CHECK (agent_id BETWEEN 1 AND 10000),
    ready       boolean          NOT NULL DEFAULT false,
    -- The agent's own estimate (PUT /agentsLocal/<id>), when it has sent one.
    local_x     double precision CHECK (local_x BETWEEN -1000 AND 1000),
    local_y     double precision CHECK (local_y BETWEEN -1000 AND 1000),
    local_theta double precision CHECK (local_theta BETWEEN -100 AND 100),
    local_at    timestamptz,
    updated_at  timestamptz      NOT NULL DEFAULT now(),
    CONSTRAINT agent_state_local_whole CHECK (
        (local_x IS NULL) = (local_y IS NULL) AND (local_x IS NULL) = (local_theta IS NULL)
        AND (local_x IS NULL) = (local_at IS NULL)
    )
);
