function m = sr_model(p)
% SR_MODEL  Model constants from one parameter struct of inputs/parameters.mat.
%   m = sr_model(P.verification)
% Fields (SI): lam (7x1 rad, bodies 0..5 then pelvis), L (6x1 spacings of bodies 0..5),
% Lfull (7x1: L then Lp, the "spacing below" L5), mass (6x1), g, com (3x6 centre of mass of
% body b from its origin, body axes: cent1, cent2, cent3 * L_b -- cent3 is a FRACTION of the
% spacing), I (3x6 principal inertia about the centre of mass, body axes, elliptic cylinder
% I11 = m(3 lb^2 + L^2)/12, I22 = m(3 la^2 + L^2)/12, I33 = m(la^2 + lb^2)/4), disc constants.
m.lam = p.Lord_Angs(:) * (pi / 180);
m.L = [p.L0; p.L1; p.L2; p.L3; p.L4; p.L5];
m.Lp = p.Lp;
m.Lfull = [m.L; p.Lp];
m.mass = [p.m0; p.m1; p.m2; p.m3; p.m4; p.m5];
m.g = p.g;
m.com = [p.cent1 * ones(1, 6); p.cent2 * ones(1, 6); p.cent3 * m.L.'];
m.I = [m.mass.' .* (3 * p.lb^2 + m.L.'.^2) / 12;
       m.mass.' .* (3 * p.la^2 + m.L.'.^2) / 12;
       m.mass.' .* (p.la^2 + p.lb^2) / 4];
m.IKp = p.IKp; m.IDp = p.IDp; m.IKt = p.IKt; m.IDt = p.IDt; m.IVD = p.IVD;
end
