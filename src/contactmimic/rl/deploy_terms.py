"""The terms' declarations for the deployment contract, defined in ``mdp/deploy_terms.py``
(the terms' layer) and re-exported here."""

from contactmimic.mdp.deploy_terms import OBSERVATION_KINDS as OBSERVATION_KINDS
from contactmimic.mdp.deploy_terms import OBSERVATION_SOURCES as OBSERVATION_SOURCES
from contactmimic.mdp.deploy_terms import FailureFields as FailureFields
from contactmimic.mdp.deploy_terms import deploy_failure as deploy_failure
from contactmimic.mdp.deploy_terms import deploy_observation as deploy_observation
from contactmimic.mdp.deploy_terms import failure_fields as failure_fields
from contactmimic.mdp.deploy_terms import observation_kind as observation_kind
from contactmimic.mdp.deploy_terms import observation_sources as observation_sources
